"""Campaigns: many runs of any loop on any executor, retried, checkpointed and resumable."""
