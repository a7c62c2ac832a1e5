-- A "keywords" rule, as an expression over one record's fields (a fragment of insert_types.sql,
-- {n} = the rule's number): the rule columns' text ({text}: the one column itself, or the columns
-- joined by newlines) contains one of $values_{n}, both upper-cased unless the rule is
-- case-sensitive ($upper_{n}).
list_bool_or(list_transform($values_{n}, lambda k: contains(
    case when $upper_{n} then upper({text}) else {text} end, k)))
