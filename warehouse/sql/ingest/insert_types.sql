-- report_types: the accident types of the batch's new reports, with the first rule (in profile
-- order) that assigned each. Every rule is evaluated in one pass over the new reports: per type,
-- one CASE over its rules in profile order (a later rule is only tried where the earlier ones did
-- not fire). Brace placeholder type_rules (in braces below): per type with rules,
-- struct_pack(accident_type := $type_T, rule := case when <rule fragment> then $rule_N ... end),
-- built from rule_in.sql / rule_keywords.sql / rule_pattern*.sql; values are bound. A type with
-- several regexes is screened first (rule_screen.sql: one pass of their alternation): `case when
-- <screen> then <every rule> else <its rules that are not patterns> end`; the screens of rare types
-- (ingest._rare) only where shared_screen passes, the alternation of all their regexes, computed
-- once per report below (brace placeholder shared_screen: a rule_screen.sql test, or false when
-- no types share one). $source.
-- Grain: one row per (source, report_id, accident_type).
insert into report_types (source, report_id, accident_type, rule)
with

screened as (              -- grain: one row per new report, with the shared screen's verdict
    select *, {shared_screen} as shared_screen
    from classified
    where status = 'new'
),

typed as (                 -- grain: one row per (new report, profile type that has rules)
    select report_id, unnest([{type_rules}]) as t
    from screened
)

select $source, report_id, t.accident_type, t.rule
from typed
where t.rule is not null
