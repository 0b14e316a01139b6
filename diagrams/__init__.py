"""Drake diagrams of falls: each ``Make*`` function builds and returns one."""
