"""foa_estimator: the FOA measurement model, the rolling-horizon estimators and their node."""
