"""MultibodyPlant and SceneGraph adapters: the scene, the dynamics snapshot, model facts."""
