"""The farm server: what every sprayer of a farm applied, where and when, in one PostgreSQL +
PostGIS database fed over MQTT by the sprayers' gateways (gateway/farmlink/), and the farm's
questions answered from it (litres and area per block, product, day and sprayer; trees sprayed and
their doses; a block's latest tree map) as a JSON API and a map page behind the HMI's login."""
