"""The paper's experiments built on run folders: module ablation (`ablation`) and the
crawler's module-failure experiment, Experiment 2 of EXPERIMENTS.md (`failure`)."""
