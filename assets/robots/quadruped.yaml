# ATRON robot 'quadruped' (format: docs/robots.md). Reference: tests/data/atron/robots.json.
# lattice: integer point, centre = lattice * 0.08 m, z-up; orientation: named lattice orientation.
name: quadruped
description: "Eight modules: four hips x1..x4 on a rigid ring and four vertical legs y1..y4."
modules:
  - {name: x1, role: "body/hip", lattice: [0, 0, 0], orientation: "+x/90"}
  - {name: x2, role: "body/hip", lattice: [1, 1, 0], orientation: "-y/90"}
  - {name: x3, role: "body/hip", lattice: [1, -1, 0], orientation: "+y/270"}
  - {name: x4, role: "body/hip", lattice: [2, 0, 0], orientation: "-x/270"}
  - {name: y1, role: "leg", lattice: [-1, 0, -1], orientation: "+z/0"}
  - {name: y2, role: "leg", lattice: [1, 2, -1], orientation: "+z/0"}
  - {name: y3, role: "leg", lattice: [1, -2, -1], orientation: "+z/0"}
  - {name: y4, role: "leg", lattice: [3, 0, -1], orientation: "+z/0"}
