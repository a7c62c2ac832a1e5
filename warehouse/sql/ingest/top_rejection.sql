-- top_rejection: the most frequent kind of rejection in this batch (the reason with its quoted
-- value left out), how many records it refused, and one full reason as an example. Reader
-- refusals and failed checks together. Grain: one row or none.
with

reasons as (               -- grain: one row per rejected record
    select reason from rejected_records
    union all
    select reason from classified where status = 'rejected'
),

kinds as (                 -- grain: one row per rejected record, with the kind of its reason
    select regexp_replace(reason, ' ''.*''', '') as kind, reason
    from reasons
)

select kind, count(*) as n, min(reason) as example
from kinds
group by kind
order by n desc, kind
limit 1
