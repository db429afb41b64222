"""The paper as a study: its scenarios, its claims ledger, the runs its report shows."""
