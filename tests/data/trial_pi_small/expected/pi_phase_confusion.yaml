type: 'matrix'
row_label: ['left_single', 'double', 'right_single']
col_label: ['left_single', 'double', 'right_single']
value: [[50.0, 0.0, 0.0], [14.0, 10.0, 9.0], [0.0, 0.0, 47.0]]
