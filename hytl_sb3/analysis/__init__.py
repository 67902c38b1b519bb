"""Analysis of finished runs: learning-curve summaries and tables, figures, and AttCAT explanations."""
