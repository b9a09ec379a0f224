"""The one error type of the core: bad scene input, named by the field that is wrong."""


class SceneError(ValueError):
    """A scene, container, material or height array was refused.

    The message always starts with the name of the offending field, for example
    ``"resolution: must be a finite number > 0 m, got -0.01"``, so adapters (the
    ROS parameter callback, the CLI) can show it as it is.
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")
