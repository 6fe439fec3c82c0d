"""The H-GRAIL agent: one module per component of the paper, and the spine that runs them (agent.py)."""
