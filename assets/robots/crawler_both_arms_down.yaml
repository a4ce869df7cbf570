# ATRON robot 'crawler_both_arms_down' (format: docs/robots.md). Reference: tests/data/atron/robots.json.
# lattice: integer point, centre = lattice * 0.08 m, z-up; orientation: named lattice orientation.
name: crawler_both_arms_down
description: "USSR's other five-module crawler: like crawler, with both arms pointing down."
modules:
  - {name: Spline, role: "spine", lattice: [0, 0, 0], orientation: "+x/90"}
  - {name: fa1, role: "shoulder", lattice: [1, 1, 0], orientation: "-y/90"}
  - {name: fa2, role: "shoulder", lattice: [1, -1, 0], orientation: "+y/270"}
  - {name: fl1, role: "arm", lattice: [1, 2, -1], orientation: "+z/0"}
  - {name: fl2, role: "arm", lattice: [1, -2, -1], orientation: "+z/0"}
