"""Files in and out: a command's output folder as one unit (``io.outputs``)."""
