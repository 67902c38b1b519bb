"""Command-line tools: hytl-train, hytl-eval, hytl-explain, hytl-plot."""
