type: 'vector_of_vector'
label: [left, right]
value:
  - value: [1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2]
  - value: [1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2]
