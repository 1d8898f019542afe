"""Self-supervised pre-training of the context encoder: masks, tasks, data and training (SPEC §6)."""
