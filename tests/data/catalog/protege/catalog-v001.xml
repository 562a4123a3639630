<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<catalog prefer="public" xmlns="urn:oasis:names:tc:entity:xmlns:xml:catalog">
    <group id="Folder Repository, directory=, recursive=false, Auto-Update=true, version=2" prefer="public" xml:base="places/">
        <uri id="Automatically generated entry, Timestamp=1734280000000" name="https://example.org/mall/places" uri="mall-places.ttl"/>
    </group>
</catalog>
