"""MJCF models and shipped policies, installed as bonnie_env.models."""
