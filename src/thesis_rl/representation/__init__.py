"""Representation learning (Ch. 4): generated dSprites, VAE / beta-VAE / VAE-GAN, disentanglement
metrics, CarRacing frames, latent codes for PPO, probes and a latent forward model."""
