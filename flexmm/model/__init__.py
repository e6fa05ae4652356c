"""Robot models: DH description, URDF generation, sidecar spec, Pinocchio models."""
