"""What a run leaves behind: the capture folder (``--capture``), plots (``--plots``), and recorders."""
