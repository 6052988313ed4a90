type: 'scalar'
value: 0.3185487941621
