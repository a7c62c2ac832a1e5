-- product_codes without a code table. Grain: one row per product code (none).
create or replace temp table product_codes (code integer, label varchar)
