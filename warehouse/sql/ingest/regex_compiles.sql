-- Whether RE2 compiles $regex (an error when it cannot, e.g. a screen too large): one row.
select regexp_matches('', $regex)
