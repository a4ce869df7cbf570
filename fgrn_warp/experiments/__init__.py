"""The paper's experiments built on run folders: module ablation (`ablation`) and the
crawler's module-failure experiment, Experiment 2 of docs/experiments.md (`failure`)."""
