-- A "keywords" rule, as an expression over one record's fields (a fragment of insert_types.sql,
-- {n} = the rule's number): a rule column ({columns}: the list literal of its staged columns)
-- contains one of $values_{n}, both upper-cased unless the rule is case-sensitive ($upper_{n}).
list_bool_or(list_transform($values_{n}, lambda k: contains(
    case when $upper_{n} then upper(array_to_string({columns}, chr(10)))
         else array_to_string({columns}, chr(10)) end, k)))
