"""what a person reads: plots, the animation, the jobs behind the CLI."""
