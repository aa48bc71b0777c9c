"""The round-off rule, where the app layer has always imported it: the rule itself is the data
model's (activegear.models.roundoff, used by models.analysis's comparisons as by the reports).
Nothing is defined here."""
from activegear.models.roundoff import (FAMILIES, RELATIVE, change_pct, clean, cv_pct, family,  # noqa: F401
                                        is_roundoff, scale_of)
