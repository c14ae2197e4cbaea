"""The world of §2: dynamics, the enemy's potential field, the outcome, the initial layouts."""
