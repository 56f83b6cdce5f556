"""Small site kinds for trying the coupling and the link: the 1-DOF bilateral example."""
