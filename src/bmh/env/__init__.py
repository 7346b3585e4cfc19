"""Environments: sled pulses and seats."""
