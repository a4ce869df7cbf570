# ATRON robot 'two_wheeler' (format: docs/robots.md). Reference: tests/data/atron/robots.json.
# lattice: integer point, centre = lattice * 0.08 m, z-up; orientation: named lattice orientation.
name: two_wheeler
description: "Three modules: an axle (skid) and two wheels with tyres; drives like a car when the wheels turn in opposite local senses."
modules:
  - {name: axle, role: "axle (body/skid)", lattice: [0, 0, -2], orientation: "+x/90"}
  - {name: wheel1, role: "wheel", lattice: [1, -1, -2], orientation: "+y/270", wheel: true}
  - {name: wheel2, role: "wheel", lattice: [1, 1, -2], orientation: "-y/90", wheel: true}
