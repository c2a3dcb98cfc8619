# The book's delivery-robot world ("Simulation of the Robot").
walls:
  - [[20, 0], [30, 20]]
  - [[70, -5], [70, 25]]
locations:
  mail: [-5, 10]
  o103: [50, 10]
  o109: [100, 10]
  storage: [101, 51]
start: {x: 0, y: 0, heading: 90}
plan: [o109, storage, o109, o103]
