type: 'vector'
label: ['all', 'left_single', 'double', 'right_single']
value: [82.3076923076923, 100.0, 30.303030303030305, 100.0]
