"""The REST API, one router per resource (docs/design.md §5): health, samples, designs, plans."""

from . import designs, health, plans, samples

ROUTERS = (health.router, samples.router, designs.router, plans.router)

__all__ = ["ROUTERS", "designs", "health", "plans", "samples"]
