-- narrative_terms: the vocabulary's narrative keywords, lower-cased as report_objects.sql
-- matches them. Grain: one row per distinct term. Reads the temp table vocabulary.
select distinct lower(value) as term
from vocabulary
where match = 'narrative_keyword'
order by term
