"""Offline analyses of the handover (paper 000) and haptic-response (paper 001) studies."""
