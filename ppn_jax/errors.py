"""The error a user's input gets: one sentence, exit code 2 at the command line."""


class ConfigError(ValueError):
    """A configuration value (or a task, or an environment object) that is not accepted; the message is one
    sentence for the user."""
