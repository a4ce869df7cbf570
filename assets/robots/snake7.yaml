# ATRON robot 'snake7' (format: docs/robots.md): the seven-module snake of Zahadat, Christensen,
# Katebi & Stoy, "Sensor-coupled fractal gene regulatory networks for locomotion control of a
# modular snake robot" (the sequel), as this project reads it (choice, docs/robots.md "The snake").
# Each module is north-mated to the one before and south-mated to the one after: a zigzag chain
# lying on the floor, every hinge axis horizontal.
name: snake7
description: "Seven modules in a chain, head m1 to tail m7: the snake of the sensor-coupled FGRN sequel (our reading)."
modules:
  - {name: m1, role: "head", lattice: [0, 0, 0], orientation: "+x/0"}
  - {name: m2, role: "body", lattice: [1, 1, 0], orientation: "+y/0"}
  - {name: m3, role: "body", lattice: [2, 2, 0], orientation: "+x/0"}
  - {name: m4, role: "body", lattice: [3, 1, 0], orientation: "-y/0"}
  - {name: m5, role: "body", lattice: [4, 0, 0], orientation: "+x/0"}
  - {name: m6, role: "body", lattice: [5, 1, 0], orientation: "+y/0"}
  - {name: m7, role: "tail", lattice: [6, 2, 0], orientation: "+x/0"}
