"""grasp_run: snapshot a BestGrasp and its cloud, screen candidates, pre-plan, and execute."""
