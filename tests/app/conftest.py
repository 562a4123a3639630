"""Settings for the app's tests: one BLAS thread for the questionnaire's fits.

The questionnaire fits its answers with scipy's L-BFGS-B
(robethichor/app/_questionnaire.py), a problem of about 17 variables that
OpenBLAS by default splits over every core. On the suite's busy 2-core
machine its threads then wait for each other: a 30-answer questionnaire
took 7.5 s of fits instead of 1.2 s with one thread (load 8), and
test_app_questionnaire.py 16 s instead of 5.5 s. It is the same fit, and
what the tests assert of it (orders, budgets, drafts) does not depend on
the thread count. The variable is set here, before
this folder's tests import numpy and before they start their agents (which
run the fits of the questionnaire's screen and inherit it); a value the
caller set is kept.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
