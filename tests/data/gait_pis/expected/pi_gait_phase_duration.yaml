type: 'vector'
label: [left stance, left swing, right stance, right swing, left double_support1, left double_support2, left single_support, right double_support1, right double_support2, right single_support]
value: [62.0, 38.0, 62.0, 38.0, 12.0, 12.0, 38.0, 12.0, 12.0, 38.0]
