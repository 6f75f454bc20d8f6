"""Front ends on top of the loop: the local control socket and its client (``bridge ctl``)."""
