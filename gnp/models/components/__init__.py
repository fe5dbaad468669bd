"""Building blocks of the GNP: point-cloud encoders, grasp embedding, set encoder, decoder."""
