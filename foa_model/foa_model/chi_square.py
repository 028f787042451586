"""Chi-square quantiles and tails for the gates, from scipy.special.

scipy.stats.chi2 gives the same numbers (its ppf and sf are these two calls), but importing
scipy.stats costs every node process about a second at start-up; scipy.special a fifth of that."""

from scipy.special import chdtrc, gammaincinv


def ppf(probability, dof):
    """The value a chi-square variable with `dof` degrees of freedom stays below with `probability`."""
    return 2.0 * gammaincinv(dof / 2.0, probability)


def sf(value, dof):
    """The probability that a chi-square variable with `dof` degrees of freedom exceeds `value`."""
    return chdtrc(dof, value)
