"""Dexterous grasps for the Inspire RH56 on a grounded affordance region: hand model, sampler, validation."""
