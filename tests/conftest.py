"""Suite-wide test settings.

Hypothesis' "too slow" health check measures data generation against wall
time; on a loaded 2-core CI machine it can fail a correct property test, so it
is suppressed. Each property test sets its own example count and has no
per-example deadline.
"""

from hypothesis import HealthCheck, settings

settings.register_profile("robethichor", suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("robethichor")
