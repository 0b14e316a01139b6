"""Drake LeafSystems: thin adapters that read ports, call fallctl's maths and write ports."""
