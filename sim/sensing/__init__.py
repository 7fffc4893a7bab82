"""What stands between the arm and its controller, as plant effects: the encoder (counts, noise,
quantization) and the transport delays (measurement and actuation), each registered in
``armlaws.sim.perturbations.registry.PERTURBATIONS`` beside the perturbations."""
