"""The command line and the live loop: the only place that wires devices, assist and feedback."""
