"""Self-supervised pre-training of the context encoder: masks, tasks, data and training (docs/method.md §6)."""
