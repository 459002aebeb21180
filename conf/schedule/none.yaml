# Nothing changes: every parameter keeps the agent's configured value.
name: none
