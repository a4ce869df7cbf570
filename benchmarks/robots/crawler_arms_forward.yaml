# Another reading of the paper's crawler (Fig. 6; docs/fidelity.md, "Morphology"): the
# spine and shoulders as `crawler`, both arms horizontal ahead of the shoulders with
# their axes along the shoulders' (y), so that an arm turns like a wheel rolling along
# x. Five modules and 10 environmental genes (Table 1), as the paper's crawler.
name: crawler_arms_forward
description: "Five modules: a spine, two shoulders fa1 fa2, arms fl1 fl2 ahead of the shoulders, axes along y."
modules:
  - {name: Spline, role: "spine", lattice: [0, 0, 0], orientation: "+x/90"}
  - {name: fa1, role: "shoulder", lattice: [1, 1, 0], orientation: "-y/90"}
  - {name: fa2, role: "shoulder", lattice: [1, -1, 0], orientation: "+y/270"}
  - {name: fl1, role: "arm (ahead, axis y)", lattice: [2, 2, 0], orientation: "-y/0"}
  - {name: fl2, role: "arm (ahead, axis y)", lattice: [2, -2, 0], orientation: "+y/0"}
