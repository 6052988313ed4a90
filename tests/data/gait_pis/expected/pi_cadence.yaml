type: 'scalar'
value: 100.0
