-- report_objects: which vocabulary objects each selected report involves, by product code,
-- product-name keyword or narrative keyword (all keywords case-insensitive substrings; of two
-- product keywords found in one name where one contains the other, only the longer counts).
-- Grain: one row per (source, report_id, object): a report that maps twice to one object counts once.
-- Reads the temp tables selected_reports, selected_batches and vocabulary (object, match, value),
-- and the warehouse's narratives; $narrative_any.
with

code_terms as (            -- grain: one row per (object, product_code)
    select distinct object, try_cast(value as integer) as product_code
    from vocabulary
    where match = 'product_code'
),

product_terms as (         -- grain: one row per (object, lower-case keyword)
    select distinct object, lower(value) as term
    from vocabulary
    where match = 'product_keyword'
),

narrative_terms as (       -- grain: one row per (object, lower-case keyword)
    select distinct object, lower(value) as term
    from vocabulary
    where match = 'narrative_keyword'
),

selected_products as (     -- grain: one row per (source, report_id, position) of a selected report
    select p.source, p.report_id, p.product_code, p.product_name
    from report_products as p
    semi join selected_reports as s on p.source = s.source and p.report_id = s.report_id
),

product_names as (         -- grain: one row per distinct product name
    select distinct product_name
    from selected_products
    where product_name is not null
),

name_terms as (            -- grain: one row per (product_name, object, term) where the term occurs
    select n.product_name, t.object, t.term
    from product_names as n
    join product_terms as t on contains(lower(n.product_name), t.term)
),

name_objects as (          -- grain: one row per (product_name, object); the most specific term wins:
                           -- a term is dropped when a longer term found in the same name contains it
                           -- ('ovens, not specified' inside 'ranges or ovens, not specified')
    select distinct m.product_name, m.object
    from name_terms as m
    anti join name_terms as longer
      on longer.product_name = m.product_name
     and length(longer.term) > length(m.term)
     and contains(longer.term, m.term)
),

by_code as (
    select p.source, p.report_id, c.object
    from selected_products as p
    join code_terms as c on p.product_code = c.product_code
),

by_name as (
    select p.source, p.report_id, n.object
    from selected_products as p
    join name_objects as n on p.product_name = n.product_name
),

lowered as materialized (  -- grain: one row per selected report with a narrative, lower-cased once
                           -- (inside the join below, lower() ran once per report and keyword)
    select r.source, r.report_id, lower(r.narrative) as text
    from reports as r
    semi join selected_batches as b on r.batch_id = b.batch_id
    where r.narrative is not null
),

narratives as (            -- grain: one row per lowered narrative that contains a narrative term:
                           -- $narrative_any is every term as one RE2 alternation of literals
                           -- (priors.inputs.any_term_pattern; null when there is none), so the
                           -- join below pairs only these few with the terms, not every report
    select source, report_id, text
    from lowered
    where regexp_matches(text, $narrative_any)
),

by_narrative as (
    select s.source, s.report_id, t.object
    from narratives as s
    join narrative_terms as t on contains(s.text, t.term)
)

select distinct source, report_id, object
from (
    select * from by_code
    union all
    select * from by_name
    union all
    select * from by_narrative
)
