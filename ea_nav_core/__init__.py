"""EA-Nav core: embodiment, geometry, augmentation, model, policy runtime, simulator."""
