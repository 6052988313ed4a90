type: 'scalar'
value: 0.11228089497293825
