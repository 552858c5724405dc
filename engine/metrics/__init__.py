"""Whirl, contact and drive statistics accumulated online, and the regime classification."""
