"""Monte-Carlo sweeps: studies of scenarios, the batched engine and the resumable driver."""
