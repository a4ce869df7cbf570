"""Reports from run folders: Table 2 and Table 3 (Experiment 2 folders) in the paper's layout beside
the paper's numbers (`tables`, `paper`), Fig. 7 (`figures`), per-folder summaries and
the whole report (`run_report`)."""
